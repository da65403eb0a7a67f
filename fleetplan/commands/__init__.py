"""One module per `fleetplan` sub-command; each exposes `register(subparsers)`."""
