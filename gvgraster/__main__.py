import sys

from gvgraster.cli import main

sys.exit(main())
