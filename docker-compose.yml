# docker compose up  ->  http://127.0.0.1:8000 (demo accounts: docker compose logs vdlab)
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
      # VDLAB_SECRET_KEY: ...         # else generated once and kept in the volume
    volumes:
      - vdlab-data:/data
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request, sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=5).status == 200 else 1)"]
      interval: 30s
      timeout: 10s
      retries: 3
      start_period: 20s
    restart: unless-stopped

volumes:
  vdlab-data:
