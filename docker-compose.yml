# docker compose up  ->  http://127.0.0.1:8000 (demo accounts: docker compose logs vdlab)
#
# The scale-out shape (README "More than one machine"), one port in front of N web processes:
#   VDLAB_DB_PASSWORD=... docker compose --profile scale up -d vdlab-init web worker proxy postgres redis
#   -> http://127.0.0.1:8080; first admin: docker compose run --rm vdlab-init vdlab user add NAME --role admin
#   more of either: docker compose --profile scale up -d --scale web=4 --scale worker=3
# (`--profile scale up` alone also starts the single-process `vdlab` service on :8000 beside it.)
services:
  vdlab:
    build: .
    image: vdlab:latest
    ports:
      - "8000:8000"
    environment:
      VDLAB_DATABASE_URL: sqlite:////data/vdlab.db
      VDLAB_WORKERS: "2"
      # VDLAB_COOKIE_SECURE: "true"   # behind an HTTPS proxy
      # VDLAB_SECRET_KEY: ...         # else generated once and kept in the database (in the volume)
    volumes:
      - vdlab-data:/data
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request, sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=5).status == 200 else 1)"]
      interval: 30s
      timeout: 10s
      retries: 3
      start_period: 20s
    restart: unless-stopped

  # ---------------------------------------------------------------------------------------------
  # profile "scale": PostgreSQL + Redis, web x N, worker x N, one nginx in front
  # ---------------------------------------------------------------------------------------------

  postgres:
    profiles: ["scale"]
    image: postgres:16
    environment:
      POSTGRES_USER: vdlab
      POSTGRES_DB: vdlab
      POSTGRES_PASSWORD: ${VDLAB_DB_PASSWORD:?set VDLAB_DB_PASSWORD (the PostgreSQL password)}
    volumes:
      - vdlab-postgres:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U vdlab -d vdlab"]
      interval: 5s
      timeout: 5s
      retries: 10
    restart: unless-stopped

  redis:
    profiles: ["scale"]
    image: redis:7
    # The queue's store: appendonly, so queued and started jobs outlive a Redis restart (the run
    # rows are in PostgreSQL either way).
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - vdlab-redis:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 5s
      retries: 10
    restart: unless-stopped

  # The migrations, once, before any web process or worker starts (every process would apply them too,
  # taking turns under an advisory lock; one place to see them fail is clearer). No demo accounts here;
  # the first admin: docker compose run --rm vdlab-init vdlab user add NAME --role admin
  vdlab-init:
    profiles: ["scale"]
    build: .
    image: vdlab:latest
    command: ["python", "-c", "import os; from backend.db.session import migrate; migrate(os.environ['VDLAB_DATABASE_URL'])"]
    environment: &scale-env
      VDLAB_DATABASE_URL: postgresql+psycopg://vdlab:${VDLAB_DB_PASSWORD:?set VDLAB_DB_PASSWORD}@postgres:5432/vdlab
      VDLAB_QUEUE_URL: redis://redis:6379/0
      # Optional: without it the secret is generated once and kept in the database, shared by all.
      VDLAB_SECRET_KEY: ${VDLAB_SECRET_KEY:-}
      # VDLAB_COOKIE_SECURE: "true"   # behind HTTPS
    depends_on:
      postgres:
        condition: service_healthy
    restart: "no"

  web:
    profiles: ["scale"]
    image: vdlab:latest
    # --proxy-headers: the client address (login limits per address) comes from nginx's
    # X-Forwarded-For; any sender is trusted because no port of this service is published.
    command: ["vdlab", "serve", "--host", "0.0.0.0", "--port", "8000", "--proxy-headers",
              "--forwarded-allow-ips", "*"]
    environment: *scale-env
    deploy:
      replicas: 2
    depends_on:
      vdlab-init:
        condition: service_completed_successfully
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request, sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=5).status == 200 else 1)"]
      interval: 10s
      timeout: 10s
      retries: 3
      start_period: 30s
    restart: unless-stopped

  worker:
    profiles: ["scale"]
    image: vdlab:latest
    # -n: simulation processes in this container, long-lived, one run at a time each (about one core each)
    command: ["vdlab", "worker", "-n", "2"]
    environment: *scale-env
    deploy:
      replicas: 2
    depends_on:
      vdlab-init:
        condition: service_completed_successfully
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    stop_grace_period: 2m  # SIGTERM: the current runs finish first
    restart: unless-stopped

  proxy:
    profiles: ["scale"]
    image: nginx:1.27
    ports:
      - "8080:8000"
    configs:
      - source: nginx-vdlab
        target: /etc/nginx/conf.d/default.conf
    depends_on:
      web:
        condition: service_healthy
    restart: unless-stopped

configs:
  nginx-vdlab:
    # Round robin over every replica of `web`: Docker's DNS (127.0.0.11) answers one address per
    # replica, and `resolve` (nginx 1.27.3+) follows replicas added, removed or restarted.
    # ($$ is a literal $ for compose.)
    content: |
      resolver 127.0.0.11 valid=10s ipv6=off;
      upstream vdlab_web {
        zone vdlab_web 64k;
        server web:8000 resolve;
      }
      server {
        listen 8000;
        client_max_body_size 2m;  # the app refuses more than VDLAB_MAX_BODY_BYTES (1 MB) itself, with a 413
        location / {
          proxy_pass http://vdlab_web;
          proxy_http_version 1.1;
          proxy_set_header Connection "";
          proxy_set_header Host $$host;
          proxy_set_header X-Forwarded-For $$proxy_add_x_forwarded_for;
          proxy_set_header X-Forwarded-Proto $$scheme;
          proxy_read_timeout 90s;  # POST /runs?wait=60 holds the answer up to a minute
          # a web process that is gone: its connection error is retried on another (never a POST
          # that was already sent: nginx does not retry non-idempotent requests by default)
          proxy_next_upstream error timeout;
        }
      }

volumes:
  vdlab-data:
  vdlab-postgres:
  vdlab-redis:
