# The API service and the transmitter/detector emulator, connected over socket:// exactly as
# the service talks to real devices over a serial link. No port is published beyond the
# host's loopback.
services:
  emulator:
    build: .
    image: laseralign:latest
    command: ["laseralign", "emulate", "--tcp", "7000", "--host", "0.0.0.0"]
    expose:
      - "7000"
      - "7001"
  api:
    build: .
    image: laseralign:latest
    depends_on:
      - emulator
    # 0.0.0.0 inside the container, published on the host's loopback only: plain HTTP is allowed
    # explicitly (--insecure-lan); reads still need the login link (`docker compose logs api`) or a token
    command: ["laseralign", "serve", "--host", "0.0.0.0", "--port", "8000", "--no-viser", "--insecure-lan",
              "--device", "socket://emulator:7000"]
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      LASERALIGN_DB_URL: sqlite:////data/laseralign.sqlite
    volumes:
      - laseralign-data:/data
volumes:
  laseralign-data:
