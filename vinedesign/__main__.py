import sys

from vinedesign.cli import main

sys.exit(main())
