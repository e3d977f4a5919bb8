# One image per role (compose.yaml builds each with its extras): EXTRAS picks the packages
# (pyproject.toml: sim, brain, vision, eval, sweep, all), MESA=1 adds the Vulkan drivers SAPIEN
# renders the camera with, so only the sim's image carries Mesa and SAPIEN.
FROM python:3.11-slim-bookworm
ARG EXTRAS=all
ARG MESA=1
RUN if [ "$MESA" = "1" ]; then \
      echo "deb http://deb.debian.org/debian bookworm-backports main" > /etc/apt/sources.list.d/backports.list \
      && apt-get update -qq \
      && apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1 \
      && rm -rf /var/lib/apt/lists/*; \
    fi
WORKDIR /opt/phasmid
COPY . .
RUN pip install --no-cache-dir ".[${EXTRAS}]"
ENV XDG_RUNTIME_DIR=/tmp/runtime
ENTRYPOINT ["python", "-m"]
