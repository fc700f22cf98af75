"""``python -m tractor_sil.cli``: the ``tractor-sil`` command."""

import sys

from tractor_sil.cli.main import main

sys.exit(main())
