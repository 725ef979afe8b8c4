# vdlab: the web service with its SQLite database on a volume at /data.
#   docker build -t vdlab . && docker run -p 8000:8000 -v vdlab-data:/data vdlab
# or: docker compose up
#
# The same image runs every process of the scale-out shape (docker-compose.yml, profile "scale";
# README "More than one machine"), each with VDLAB_DATABASE_URL=postgresql+psycopg://... and
# VDLAB_QUEUE_URL=redis://...:
#   web process:  vdlab serve --host 0.0.0.0 --port 8000 --proxy-headers --forwarded-allow-ips '*'
#   worker:       vdlab worker -n 2          (runs from the queue; psycopg and redis are dependencies)
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    VDLAB_DATABASE_URL=sqlite:////data/vdlab.db

WORKDIR /app
COPY pyproject.toml README.md ./
COPY models ./models
COPY labs ./labs
COPY backend ./backend
COPY frontend ./frontend
# Installed in place (-e) so the static frontend beside backend/ is served: it is not package data.
RUN pip install -e . \
 && useradd --create-home --uid 1000 vdlab \
 && mkdir -p /data && chown vdlab:vdlab /data

USER vdlab
# The numba kernels of the AWD model and the handling car compiled once at build time into the user's
# cache (~/.cache/numba: /app is not writable for this user), so no worker compiles them on its first run.
RUN vdlab run awd-coupling split-mu-corner > /dev/null \
 && vdlab run handling-linear step-steer > /dev/null
VOLUME ["/data"]
EXPOSE 8000

# The demo seeding is idempotent and prints the demo accounts to the log; the server secret is
# generated on first start and kept in the database (so every process on it shares one).
CMD ["sh", "-c", "vdlab demo && exec vdlab serve --host 0.0.0.0 --port 8000"]
