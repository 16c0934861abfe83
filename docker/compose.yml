# rfvol: the planning service with its SQLite database on a named volume.
#   docker compose -f docker/compose.yml up --build      → http://localhost:8000/docs
# Every RFVOL_* setting is listed with its default; override in the shell or an .env file.
name: rfvol
services:
  rfvol:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: rfvol:0.1.0
    ports:
      - "8000:8000"
    volumes:
      - rfvol-data:/data
    environment:
      RFVOL_HOST: "0.0.0.0"                          # listen address inside the container
      RFVOL_PORT: "8000"                             # listen port inside the container
      RFVOL_DATABASE: /data/rfvol.sqlite3            # SQLite file: meshes, scenes, versions, plans (compose.scale.yml: PostgreSQL)
      RFVOL_DATABASE_POOL: ${RFVOL_DATABASE_POOL:-10}             # most connections to a PostgreSQL database
      RFVOL_DATABASE_TIMEOUT: ${RFVOL_DATABASE_TIMEOUT:-10.0}     # seconds to wait for PostgreSQL (503 beyond)
      RFVOL_MESHES_DIR: /app/meshes                  # bundled meshes served by GET /meshes
      RFVOL_BACKEND: ${RFVOL_BACKEND:-auto}          # distance backend: auto | open3d | reference
      RFVOL_FIELD_BAND: ${RFVOL_FIELD_BAND:-4.0}                # obstacles exact within this band of where they decide (0: everywhere)
      RFVOL_MAX_VOXELS: ${RFVOL_MAX_VOXELS:-32000000}           # largest grid a scene may ask for
      RFVOL_DASK_SCHEDULER: ${RFVOL_DASK_SCHEDULER:-}             # tcp://host:port: builds' distances on that Dask cluster
      RFVOL_DASK_FALLBACK: ${RFVOL_DASK_FALLBACK:-true}           # the cluster failing mid-build: finish the build here
      RFVOL_SYNC_BUILD_VOXELS: ${RFVOL_SYNC_BUILD_VOXELS:-300000}  # up to this, POST /scenes waits and answers 201
      RFVOL_MAX_UPLOAD_BYTES: ${RFVOL_MAX_UPLOAD_BYTES:-67108864}  # largest mesh upload (multipart body)
      RFVOL_MAX_JSON_BYTES: ${RFVOL_MAX_JSON_BYTES:-4194304}       # largest JSON (non-multipart) body: 413 beyond
      RFVOL_MAX_JSON_DEPTH: ${RFVOL_MAX_JSON_DEPTH:-32}            # deepest nesting in a JSON body: 422 beyond
      RFVOL_MAX_TEXT_BYTES: ${RFVOL_MAX_TEXT_BYTES:-65536}         # largest free-form value kept with a scene
      RFVOL_MAX_TRIANGLES: ${RFVOL_MAX_TRIANGLES:-2000000}        # most triangles in one upload and in one scene
      RFVOL_MAX_OBSTACLES: ${RFVOL_MAX_OBSTACLES:-64}             # most obstacles in one scene
      RFVOL_MAX_VIA: ${RFVOL_MAX_VIA:-32}                         # most via sites in one plan
      RFVOL_MAX_BUILDS: ${RFVOL_MAX_BUILDS:-1}                    # scene builds running at once
      RFVOL_BUILD_LEASE: ${RFVOL_BUILD_LEASE:-30.0}               # seconds a build's claim lasts unless renewed
      RFVOL_MAX_QUEUED_BUILDS: ${RFVOL_MAX_QUEUED_BUILDS:-8}      # builds waiting before 503
      RFVOL_PLAN_WORKERS: ${RFVOL_PLAN_WORKERS:-2}                # threads for plans, roadmaps, slices
      RFVOL_SMALL_BUILD_WORKERS: ${RFVOL_SMALL_BUILD_WORKERS:-1}  # threads for builds up to RFVOL_SYNC_BUILD_VOXELS
      RFVOL_RENDER_WORKERS: ${RFVOL_RENDER_WORKERS:-2}            # threads drawing PNG snapshots and slices
      RFVOL_MAX_QUEUED_RENDERS: ${RFVOL_MAX_QUEUED_RENDERS:-8}    # drawings waiting before 503
      RFVOL_LOADED_SCENES: ${RFVOL_LOADED_SCENES:-8}              # built scenes kept in memory
      RFVOL_LOADED_BYTES: ${RFVOL_LOADED_BYTES:-4294967296}       # bytes of built scenes kept in memory
      RFVOL_MESH_CACHE_BYTES: ${RFVOL_MESH_CACHE_BYTES:-268435456}    # bytes of parsed meshes kept in memory
      RFVOL_SCENE_CACHE_BYTES: ${RFVOL_SCENE_CACHE_BYTES:-536870912}  # bytes of validated scenes kept in memory
      RFVOL_PLANS_KEPT: ${RFVOL_PLANS_KEPT:-1000}                 # plans stored per scene; the oldest dropped beyond
      RFVOL_API_KEY: ${RFVOL_API_KEY:-}                           # set to require header X-API-Key
      RFVOL_CORS_ORIGINS: ${RFVOL_CORS_ORIGINS:-[]}               # JSON list of allowed origins
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=4).status != 200)"]
      interval: 30s
      timeout: 5s
      start_period: 30s
      retries: 3
volumes:
  rfvol-data:
