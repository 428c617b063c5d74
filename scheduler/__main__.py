"""``python -m scheduler`` is ``python -m scheduler.run``."""
from scheduler.run import main

raise SystemExit(main())
