"""The ``tractor-sil`` command (argparse, a module per command family) and the launchers' checks.
The top floor: nothing in ``tractor_sil`` imports it."""
