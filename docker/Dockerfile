# rfvol service image. Build from the repository root:
#   docker compose -f docker/compose.yml up --build
# The install steps are the ones .ci/setup runs (tests/service/test_deploy.py and
# test_system_libraries.py keep them in step).

# The viewer's three.js, from the npm registry at the version service/viewer/package-lock.json pins
FROM node:20-slim AS viewer
WORKDIR /viewer
COPY service/viewer/package.json service/viewer/package-lock.json ./
RUN npm ci --no-audit --no-fund --loglevel=error

FROM python:3.11-slim

# The system libraries open3d's wheel links and does not bundle (GL, EGL, X11, udev, libusb,
# libidn2; libgomp for open3d 0.18): the list .ci/setup installs, checked against the wheel's
# ELF entries by tests/service/test_system_libraries.py
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends libgl1 libegl1 libx11-6 libudev1 libusb-1.0-0 libidn2-0 libgomp1 \
 && rm -rf /var/lib/apt/lists/*

RUN useradd --create-home --uid 10001 rfvol
WORKDIR /app
COPY pyproject.toml README.md ./
COPY rfvol ./rfvol
COPY service ./service
COPY meshes ./meshes
COPY --from=viewer /viewer/node_modules ./service/viewer/node_modules
# editable, as in .ci/setup: the service finds the bundled meshes/ beside its package; the
# package's own bytecode is written now, as /app stays read-only to the service user
RUN python -m pip install --no-cache-dir --upgrade pip \
 && python -m pip install --no-cache-dir -e '.[service,dask,postgresql]' \
 && python -m compileall -q rfvol service

# numba caches a kernel beside its source only where that folder is writable, and /app is root's:
# the cache gets a folder of its own, owned by the service user, who compiles the kernels into it
# (compiled as root, the cache would be unusable to rfvol, and every container would compile again)
ENV NUMBA_CACHE_DIR=/var/cache/rfvol/numba
RUN mkdir -p /data "$NUMBA_CACHE_DIR" && chown rfvol:rfvol /data "$NUMBA_CACHE_DIR"
USER rfvol
# import open3d here, so a missing system library fails the build, not the first scene's speed
RUN python -c "import open3d; from rfvol.kernels import compile_kernels; compile_kernels()"

ENV RFVOL_HOST=0.0.0.0 \
    RFVOL_PORT=8000 \
    RFVOL_DATABASE=/data/rfvol.sqlite3
VOLUME /data
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
  CMD ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=4).status != 200)"]
CMD ["rfvol-service"]
