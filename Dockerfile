# usvdash: the dashboard on the embedded simulator. Model files are fetched at build time by the
# project's own download command (public URLs + sha256); mount a folder on /models to keep your own.
FROM python:3.11-slim
RUN apt-get update && apt-get install -y --no-install-recommends libgl1 libglib2.0-0 \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY usvdash ./usvdash
COPY web ./web
RUN pip install --no-cache-dir .
ENV USVDASH_MODEL_DIR=/models USVDASH_WEB_DIR=/app/web
RUN usvdash models fetch
EXPOSE 8000
# Binding beyond loopback: set USVDASH_API__OPERATOR_TOKENS and put TLS in front (the server warns).
CMD ["usvdash", "serve", "--host", "0.0.0.0", "--port", "8000"]
