import sys

from lsm_plot.cli import main

sys.exit(main())
