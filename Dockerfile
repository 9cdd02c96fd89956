# usvdash: the dashboard on the embedded simulator. Every model file ships inside the package (licences,
# sha256 and origins in usvdash/models/NOTICE.md); mount a folder on /models for files of your own.
FROM python:3.11-slim
RUN apt-get update && apt-get install -y --no-install-recommends libgl1 libglib2.0-0 \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY usvdash ./usvdash
COPY web ./web
RUN pip install --no-cache-dir .
ENV USVDASH_MODEL_DIR=/models USVDASH_WEB_DIR=/app/web
EXPOSE 8000
# Binding beyond loopback: set USVDASH_API__OPERATOR_TOKENS and put TLS in front (the server warns).
CMD ["usvdash", "serve", "--host", "0.0.0.0", "--port", "8000"]
