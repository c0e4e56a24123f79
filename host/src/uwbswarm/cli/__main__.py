"""`python -m uwbswarm.cli`: the same as the `uwbswarm` command."""

from uwbswarm.cli import main

raise SystemExit(main())
