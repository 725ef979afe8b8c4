# vdlab: the web service with its SQLite database on a volume at /data.
#   docker build -t vdlab . && docker run -p 8000:8000 -v vdlab-data:/data vdlab
# or: docker compose up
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
VOLUME ["/data"]
EXPOSE 8000

# The demo seeding is idempotent and prints the demo accounts to the log; the server secret is
# generated on first start and kept beside the database (/data/vdlab.db.secret).
CMD ["sh", "-c", "vdlab demo && exec vdlab serve --host 0.0.0.0 --port 8000"]
