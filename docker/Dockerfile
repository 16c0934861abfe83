# rfvol service image. Build from the repository root:
#   docker compose -f docker/compose.yml up --build
# The install steps are the ones .ci/setup runs (tests/service/test_deploy.py keeps them in step).

# The viewer's three.js, from the npm registry at the version service/viewer/package-lock.json pins
FROM node:20-slim AS viewer
WORKDIR /viewer
COPY service/viewer/package.json service/viewer/package-lock.json ./
RUN npm ci --no-audit --no-fund --loglevel=error

FROM python:3.11-slim

# open3d's shared libraries need libusb-1.0-0 and libgomp1
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends libusb-1.0-0 libgomp1 \
 && rm -rf /var/lib/apt/lists/*

RUN useradd --create-home --uid 10001 rfvol
WORKDIR /app
COPY pyproject.toml README.md ./
COPY rfvol ./rfvol
COPY service ./service
COPY meshes ./meshes
COPY --from=viewer /viewer/node_modules ./service/viewer/node_modules
# editable, as in .ci/setup: the service finds the bundled meshes/ beside its package
RUN python -m pip install --no-cache-dir --upgrade pip \
 && python -m pip install --no-cache-dir -e '.[service]'
# compile the numba kernels into their cache beside the package, so no container compiles them again
RUN python -c "from rfvol.kernels import compile_kernels; compile_kernels()"

RUN mkdir /data && chown rfvol:rfvol /data
USER rfvol
ENV RFVOL_HOST=0.0.0.0 \
    RFVOL_PORT=8000 \
    RFVOL_DATABASE=/data/rfvol.sqlite3
VOLUME /data
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
  CMD ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=4).status != 200)"]
CMD ["rfvol-service"]
