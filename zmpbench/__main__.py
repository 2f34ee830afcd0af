import sys

from zmpbench.cli import main

sys.exit(main())
