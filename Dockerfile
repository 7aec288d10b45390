# ngif-serve: the CPU inference server (no torch), with the default model and the viewer inside.
# Build from the repository root, after ngif_serve/models/default.onnx is in place:
#   docker build -t ngif-serve .
#   docker run --rm -p 8000:8000 ngif-serve
# tests/serve/test_serve_install.py runs the same install steps (the RUN lines below that name
# /opt/ngif) in a fresh virtual environment and starts the server from it.

# --- the viewer's JavaScript, vendored from the npm registry -----------------------------------
FROM node:20-bookworm-slim AS viewer
WORKDIR /src/ngif_serve/static
COPY ngif_serve/static/package.json ngif_serve/static/package-lock.json ngif_serve/static/vendor.sh ./
RUN sh vendor.sh

# --- runtime ----------------------------------------------------------------------------------
FROM python:3.11-slim-bookworm
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /src
COPY pyproject.toml README.md ./
COPY ngif_serve ngif_serve
COPY ngif_train ngif_train
COPY export export
COPY ngif_ray ngif_ray
COPY --from=viewer /src/ngif_serve/static/vendor ngif_serve/static/vendor
RUN python -m venv /opt/ngif
RUN /opt/ngif/bin/pip install /src
RUN /opt/ngif/bin/python -c "from ngif_serve.api.settings import default_model_path as p; assert p().is_file(), f'{p()} missing'" \
    && rm -rf /src \
    && useradd --system --uid 10001 --no-create-home --shell /usr/sbin/nologin ngif
ENV PATH=/opt/ngif/bin:$PATH
WORKDIR /
USER ngif
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=120s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/v2/health/live', timeout=4)"]
CMD ["python", "-m", "ngif_serve", "--host", "0.0.0.0", "--port", "8000"]
