"""`python -m warp_quad.bench`: see warp_quad.bench."""

import sys

from warp_quad.bench import main

sys.exit(main())
