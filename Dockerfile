# One image for every phasmid service; compose.yaml picks the module per container.
FROM python:3.11-slim-bookworm
RUN echo "deb http://deb.debian.org/debian bookworm-backports main" > /etc/apt/sources.list.d/backports.list \
 && apt-get update -qq \
 && apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1 \
 && apt-get install -y -qq git \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /opt/phasmid
COPY . .
RUN pip install --no-cache-dir .
ENV XDG_RUNTIME_DIR=/tmp/runtime
ENTRYPOINT ["python", "-m"]
