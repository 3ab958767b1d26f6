"""``python -m servo.cli``: the ``handservo`` command line."""

import sys

from . import main

sys.exit(main())
