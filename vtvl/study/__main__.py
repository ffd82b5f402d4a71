"""`python -m vtvl.study run|pareto|export|status ...` (the same commands as `vtvl study ...`)."""
import sys

from vtvl.study.cli import main

sys.exit(main())
