"""Ray Serve: the server's FastAPI app (``ngif_serve.api.app.create_app``) as a deployment with
replicas, each loading the model itself (the app's lifespan) and keeping its own admission control.

``serve run ngif_ray.serve:app_builder replicas=2`` or ``serve.run(deployment(settings, 2))``; the
KubeRay ``RayService`` in docs/motions.md names the same builder.
"""

from __future__ import annotations

from fastapi import FastAPI
from ray import serve
from ray.serve import Application

from ngif_serve.api.app import create_app
from ngif_serve.api.settings import Settings
from ngif_serve.cli import build_parser


def deployment(settings: Settings, replicas: int) -> Application:
    """``replicas`` copies of the app, each on ``settings.threads`` CPUs."""

    def build() -> FastAPI:  # on each replica: the app holds threads and locks, never pickled
        return create_app(settings)

    @serve.deployment(num_replicas=replicas, ray_actor_options={"num_cpus": settings.threads})
    @serve.ingress(build)
    class NgifServe:
        """One replica of ngif-serve's app."""

    return NgifServe.bind()


def app_builder(args: dict[str, str]) -> Application:
    """``serve run ngif_ray.serve:app_builder replicas=2 max-inflight=2`` (or a RayService's
    ``args``): ``replicas``, and any ngif-serve flag, checked as the CLI checks it."""
    options = dict(args)
    replicas = int(options.pop("replicas", "1"))
    flags = [item for key, value in options.items() for item in (f"--{key.replace('_', '-')}", str(value))]
    return deployment(Settings(**vars(build_parser().parse_args(flags))), replicas)
