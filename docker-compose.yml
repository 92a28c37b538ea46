# The API service on the simulated transmitter. (The serial emulator service joins it when
# the device layer lands: see issue "The service".)
services:
  api:
    build: .
    image: laseralign:latest
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      LASERALIGN_DEVICE: sim
      LASERALIGN_DB_URL: sqlite:////data/laseralign.sqlite
    volumes:
      - laseralign-data:/data
volumes:
  laseralign-data:
