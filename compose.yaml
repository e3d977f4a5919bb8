# phasmid over several hosts: the official zenoh router plus one container per service, each from
# the image of its role in cli/deployment.toml (sim: SAPIEN and Mesa; brain and vision without
# them; tests/test_deployment.py checks this file against the deployment). Every service reaches
# the router by name; move one to another host by pointing its --router at that host's router.
# Recordings land in ./runs on the recorder's host.
x-phasmid: &phasmid
  depends_on: [router]
  restart: on-failure
  environment:
    PHASMID_ROUTER: tcp/router:7447

x-sim: &sim
  <<: *phasmid
  image: phasmid-sim:latest
  build: { context: ., args: { EXTRAS: sim, MESA: "1" } }

x-brain: &brain
  <<: *phasmid
  image: phasmid-brain:latest
  build: { context: ., args: { EXTRAS: brain, MESA: "0" } }

x-vision: &vision
  <<: *phasmid
  image: phasmid-vision:latest
  build: { context: ., args: { EXTRAS: vision, MESA: "0" } }

services:
  router:
    image: eclipse/zenoh:1.10.2
    command: ["--listen", "tcp/0.0.0.0:7447", "--no-multicast-scouting"]
    ports: ["7447:7447"]

  sim:
    <<: *sim
    command: ["phasmid.services.sim", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]

  recorder:
    <<: *sim
    command: ["phasmid.services.recorder", "--router", "tcp/router:7447", "--set", "time.mode=realtime",
              "--out", "/runs/run.mcap"]
    volumes: ["./runs:/runs"]

  legs-local:
    <<: *brain
    command: ["phasmid.services.legs.local", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]

  legs-motor:
    <<: *brain
    command: ["phasmid.services.legs.motor", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]

  patterns:
    <<: *brain
    command: ["phasmid.services.patterns", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]

  control:
    <<: *brain
    command: ["phasmid.services.control", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]

  braitenberg:
    <<: *vision
    command: ["phasmid.services.braitenberg", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]
    profiles: ["braitenberg"]
