# rllib-encircle on the official Ray image of the Ray version pinned in pyproject.toml.
#
#   docker build -t rllib-encircle .                          # CPU image (CPU-only torch)
#   docker run --rm --shm-size=2g rllib-encircle eval --policy scripted --robots 8 --obstacles 2
#
# GPU image: a CUDA tag of the same Ray release and torch from PyPI (its Linux wheels bundle CUDA):
#   docker build -t rllib-encircle:gpu --build-arg RAY_TAG=2.60.1-py311-gpu \
#     --build-arg TORCH_INDEX=https://pypi.org/simple .
# Any RAY_TAG must keep the Ray version that pyproject.toml pins (tests/test_deploy.py checks the
# default) and a Python that requires-python admits. docs/cluster.md has the cluster side.
ARG RAY_TAG=2.60.1-py311-cpu
FROM rayproject/ray:${RAY_TAG}

# Where torch comes from: the CPU index keeps pip from pulling a multi-GB CUDA build into the CPU image.
ARG TORCH_INDEX=https://download.pytorch.org/whl/cpu
ARG TORCH_VERSION=2.13.0

LABEL org.opencontainers.image.title="rllib-encircle" \
      org.opencontainers.image.description="Multi-robot target encirclement with graph-attention PPO on Ray RLlib" \
      org.opencontainers.image.version="0.1.0" \
      org.opencontainers.image.licenses="Apache-2.0"

# The image's own non-root user `ray` (uid 1000, group users = gid 100), by number so that Kubernetes
# can check runAsNonRoot. It owns the image's Python environment, so pip installs into it.
USER 1000:100
# No OMP_WAIT_POLICY here: `import rllib_encircle` makes every process wait passively, and `encircle
# train` gives its job's workers GOMP_SPINCOUNT so that the learner spins (rllib_encircle/cpu_waiting.py).
# Setting either variable here would count as the user's choice and switch that off.
ENV PYTHONUNBUFFERED=1
WORKDIR /home/ray/rllib-encircle

# torch first, in its own layer: the ray image has no torch, and the installs below must find
# `torch>=2.5` already satisfied instead of resolving it (a CUDA build) from PyPI.
RUN pip install --no-cache-dir --index-url "${TORCH_INDEX}" "torch==${TORCH_VERSION}"

# The other dependencies in their own layer, read from pyproject.toml alone, so that editing the source
# does not reinstall them. ray[rllib,tune]==2.60.1 is already in the image, so pip adds only the rest.
COPY --chown=1000:100 pyproject.toml ./
RUN python -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" \
        > /tmp/requirements.txt \
    && pip install --no-cache-dir -r /tmp/requirements.txt \
    && rm /tmp/requirements.txt

# Then the package itself, without touching the dependencies. Owned by ray: setuptools writes build/ and
# *.egg-info into the source tree.
COPY --chown=1000:100 README.md ./
COPY --chown=1000:100 rllib_encircle/ rllib_encircle/
RUN pip install --no-cache-dir --no-deps . && encircle --help > /dev/null

# Run from this folder: `encircle train --config tune_configs/NAME.yaml` takes a relative path.
COPY --chown=1000:100 tune_configs/ tune_configs/
COPY --chown=1000:100 foxglove/ foxglove/

ENTRYPOINT ["encircle"]
CMD ["--help"]
