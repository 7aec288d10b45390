"""The HTTP service over the engine: app factory, routes, schemas, errors, middleware, admission, settings."""
