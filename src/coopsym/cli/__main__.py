"""``python -m coopsym.cli``."""
import sys

from . import main

sys.exit(main())
