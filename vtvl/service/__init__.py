"""The batch optimisation service: a FastAPI application over the study store.

    from vtvl.service import create_app, load_config
    app = create_app(load_config("deploy/config.example.toml"))

Layout (tiny modules): ``config`` (settings and API tokens from a TOML
file), ``deps`` (the routes' typed dependencies: store, configuration,
relay, report cache), ``auth`` (bearer tokens, local single-user mode),
``limits`` (request body size), ``relay`` (LCM progress -> SSE
subscribers), ``submit`` (study validation and work bounds for untrusted
input), ``models`` (response schemas), ``routes/`` (the REST v1 routes),
``main`` (the app factory and ``vtvl serve``). The service uses ``vtvl.study``'s store; nothing in
``vtvl.study`` imports the service.
"""


def __getattr__(name):  # lazy: `vtvl serve --help` and the worker need no FastAPI
    if name in ("ServiceConfig", "TokenConfig", "load_config"):
        from vtvl.service import config
        return getattr(config, name)
    if name == "create_app":
        from vtvl.service.main import create_app
        return create_app
    raise AttributeError(name)
