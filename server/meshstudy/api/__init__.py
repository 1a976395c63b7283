"""HTTP layer: thin FastAPI routers, auth and load-or-404 dependencies, the app factory."""
