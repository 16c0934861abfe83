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
      RFVOL_DATABASE: /data/rfvol.sqlite3            # SQLite file: meshes, scenes, versions, plans
      RFVOL_MESHES_DIR: /app/meshes                  # bundled meshes served by GET /meshes
      RFVOL_BACKEND: ${RFVOL_BACKEND:-auto}          # distance backend: auto | open3d | reference
      RFVOL_UPDATE_BAND: ${RFVOL_UPDATE_BAND:-4.0}              # moved obstacles queried exactly within this band (0: everywhere)
      RFVOL_MAX_VOXELS: ${RFVOL_MAX_VOXELS:-4000000}            # largest grid a scene may ask for
      RFVOL_SYNC_BUILD_VOXELS: ${RFVOL_SYNC_BUILD_VOXELS:-300000}  # up to this, POST /scenes waits and answers 201
      RFVOL_MAX_UPLOAD_BYTES: ${RFVOL_MAX_UPLOAD_BYTES:-67108864}  # largest request body
      RFVOL_MAX_TRIANGLES: ${RFVOL_MAX_TRIANGLES:-2000000}        # most triangles in one upload and in one scene
      RFVOL_MAX_OBSTACLES: ${RFVOL_MAX_OBSTACLES:-64}             # most obstacles in one scene
      RFVOL_MAX_VIA: ${RFVOL_MAX_VIA:-32}                         # most via sites in one plan
      RFVOL_MAX_BUILDS: ${RFVOL_MAX_BUILDS:-1}                    # scene builds running at once
      RFVOL_MAX_QUEUED_BUILDS: ${RFVOL_MAX_QUEUED_BUILDS:-8}      # builds waiting before 503
      RFVOL_PLAN_WORKERS: ${RFVOL_PLAN_WORKERS:-2}                # threads for plans, roadmaps, slices
      RFVOL_LOADED_SCENES: ${RFVOL_LOADED_SCENES:-8}              # built scenes kept in memory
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
