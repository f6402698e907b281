import sys

from remnant.cli import main

sys.exit(main())
