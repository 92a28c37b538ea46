# laseralign service image. Inside the container the service must listen on all interfaces
# to be reachable through the published port; docker-compose.yml publishes it on the host's
# loopback only.
FROM python:3.11-slim
WORKDIR /app
COPY requirements.lock pyproject.toml README.md ./
RUN pip install --no-cache-dir -r requirements.lock
COPY api_schema ./api_schema
COPY backend ./backend
COPY frontend ./frontend
COPY sim ./sim
RUN pip install --no-cache-dir --no-deps -e .
ENV LASERALIGN_DB_URL=sqlite:////data/laseralign.sqlite
VOLUME ["/data"]
EXPOSE 8000
CMD ["laseralign", "serve", "--host", "0.0.0.0", "--port", "8000"]
