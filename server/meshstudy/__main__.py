import sys

from meshstudy.cli import main

sys.exit(main())
