# rfvol scaled out: two API processes behind one port, PostgreSQL as their shared store, and a
# Dask cluster (a scheduler and two single-threaded workers) computing the builds' distances.
#   docker compose -f docker/compose.scale.yml up --build      → http://localhost:8000/docs
# Set RFVOL_DB_PASSWORD (shell or .env) before the first start; it goes into a URL, so write a
# password with / # ? @ : % percent-encoded (%2F %23 %3F %40 %3A %25). Any other RFVOL_* setting
# (docker/compose.yml lists them all) can be added to the api service's environment below.
# docs/service.md ("Scaled out") explains the arrangement.
name: rfvol-scale

x-rfvol-image: &rfvol-image
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: rfvol:0.1.0

services:
  db:
    image: postgres:16-bookworm
    environment:
      POSTGRES_USER: rfvol
      POSTGRES_PASSWORD: ${RFVOL_DB_PASSWORD:-rfvol}
      POSTGRES_DB: rfvol
    volumes:
      - rfvol-db:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "rfvol", "-d", "rfvol"]
      interval: 5s
      timeout: 5s
      retries: 10
    restart: unless-stopped

  scheduler:
    <<: *rfvol-image
    command: ["dask", "scheduler", "--host", "0.0.0.0", "--port", "8786", "--dashboard-address", ":8787"]
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 8786), 4).close()"]
      interval: 10s
      timeout: 5s
      retries: 6
    restart: unless-stopped

  worker:
    <<: *rfvol-image
    # one single-threaded worker process per container; the image has rfvol, so jobs unpickle there
    command: ["dask", "worker", "tcp://scheduler:8786", "--nworkers", "1", "--nthreads", "1", "--dashboard-address", ":0"]
    depends_on:
      scheduler:
        condition: service_healthy
    # the image's check asks the API on port 8000, which a worker does not serve; the scheduler
    # judges a worker's health (it drops one that stops answering its heartbeats)
    healthcheck:
      disable: true
    deploy:
      replicas: 2
    restart: unless-stopped

  api:
    <<: *rfvol-image
    environment:
      RFVOL_HOST: "0.0.0.0"
      RFVOL_PORT: "8000"
      RFVOL_DATABASE: postgresql://rfvol:${RFVOL_DB_PASSWORD:-rfvol}@db:5432/rfvol
      RFVOL_DASK_SCHEDULER: tcp://scheduler:8786
      RFVOL_DASK_FALLBACK: ${RFVOL_DASK_FALLBACK:-true}
      RFVOL_BUILD_LEASE: ${RFVOL_BUILD_LEASE:-30.0}
      RFVOL_API_KEY: ${RFVOL_API_KEY:-}
    depends_on:
      db:
        condition: service_healthy
      scheduler:
        condition: service_healthy
    deploy:
      replicas: 2
    restart: unless-stopped

  proxy:
    image: nginx:1.28-alpine
    volumes:
      - ./nginx.conf:/etc/nginx/conf.d/default.conf:ro
    ports:
      - "8000:80"
    depends_on:
      api:
        condition: service_healthy
    restart: unless-stopped

volumes:
  rfvol-db:
