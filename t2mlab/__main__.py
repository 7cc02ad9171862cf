from t2mlab.cli import main

raise SystemExit(main())
