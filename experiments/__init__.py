"""Research scripts (not installed); a package only so that their tests import as experiments.tests."""
