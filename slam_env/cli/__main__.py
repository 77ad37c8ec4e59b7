import sys

from slam_env.cli import main

sys.exit(main())
