# One image for both HIL nodes (plant_node, ecu_node), the hevhil console and the
# dashboard (the `dashboard` extra is installed).
#
#   docker build -t hevhil .                                  # online: python:3.12-slim + PyPI
#   docker build -t hevhil --build-arg BASE_IMAGE=hevhil-base:bookworm \
#                --build-arg WHEELS=.ci/cache/docker-wheels .  # offline: local base + wheels
#
# WHEELS names a folder inside the build context holding every wheel the install
# needs (dependencies and setuptools for building the project wheel); with it,
# nothing is fetched from the network. Both stages use the same base, so the
# venv's interpreter link stays valid when copied.
ARG BASE_IMAGE=python:3.12-slim

FROM ${BASE_IMAGE} AS build
ARG WHEELS=
# A venv rather than the system python: Debian's python3 has no pip module.
RUN python3 -m venv /opt/venv
COPY . /src
# Build the project into a wheel, then install that wheel (not the source tree).
RUN set -eu; \
    if [ -n "$WHEELS" ]; then offline="--no-index --find-links /src/$WHEELS"; else offline=""; fi; \
    /opt/venv/bin/pip wheel --no-cache-dir --no-deps $offline -w /dist /src; \
    /opt/venv/bin/pip install --no-cache-dir $offline "$(ls /dist/hevhil-*.whl)[dashboard]"; \
    /opt/venv/bin/pip check

FROM ${BASE_IMAGE}
# The wheel ships the DBC and default config as package data; these copies and
# variables make the image's resolution explicit and easy to override with a mount.
COPY dbc/ /opt/hevhil/dbc/
COPY config/ /opt/hevhil/config/
COPY --from=build /opt/venv /opt/venv
COPY docker/entrypoint.py /usr/local/lib/hevhil/entrypoint.py
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    HEVHIL_DBC=/opt/hevhil/dbc/hev_powertrain.dbc \
    HEVHIL_CONFIG=/opt/hevhil/config
# The compiled kernels' cache, warmed here at build: a container starts its nodes on loaded
# machine code instead of compiling for tens of seconds. numba uses a cache directory only
# if it can write to it, and compose may run the nodes as the owner of ./runs: hence a+rwX.
# numba keys its cache on the CPU it compiled for: for a generic x86-64, the image's cache
# fits whichever machine runs it (the build machine's CPU would make every other one compile).
ENV NUMBA_CACHE_DIR=/opt/hevhil/numba-cache NUMBA_CPU_NAME=generic
RUN /opt/venv/bin/python -m hevhil.harness.warm && chmod -R a+rwX /opt/hevhil/numba-cache
# /runs is where compose mounts ./runs for summaries and frame logs.
RUN useradd --uid 10001 --user-group --create-home --shell /usr/sbin/nologin hevhil \
    && mkdir -p /runs && chown hevhil:hevhil /runs
USER hevhil
WORKDIR /runs
# Runs the command as is for a non-root start; compose starts as root so the
# entrypoint can switch to the owner of the ./runs mount (see the script).
ENTRYPOINT ["/opt/venv/bin/python", "/usr/local/lib/hevhil/entrypoint.py"]
CMD ["hevhil", "--help"]
