"""``python -m nbvplan.cli``: the command line (as ``torchrun -m nbvplan.cli train fit`` runs it)."""

from . import main

main()
