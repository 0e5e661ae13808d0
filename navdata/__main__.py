import sys

from navdata.cli import main

sys.exit(main())
