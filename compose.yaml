# phasmid over several hosts: the official zenoh router plus one container per service.
# Every service reaches the router by name; move any of them to another host by pointing its
# --router at that host's router endpoint. Recordings land in ./runs on the recorder's host.
x-phasmid: &phasmid
  build: .
  image: phasmid:latest
  depends_on: [router]
  restart: on-failure
  environment:
    PHASMID_ROUTER: tcp/router:7447

services:
  router:
    image: eclipse/zenoh:1.10.2
    command: ["--listen", "tcp/0.0.0.0:7447", "--no-multicast-scouting"]
    ports: ["7447:7447"]

  sim:
    <<: *phasmid
    command: ["phasmid.services.sim", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]

  legs-local:
    <<: *phasmid
    command: ["phasmid.services.legs.local", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]

  legs-motor:
    <<: *phasmid
    command: ["phasmid.services.legs.motor", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]

  patterns:
    <<: *phasmid
    command: ["phasmid.services.patterns", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]

  control:
    <<: *phasmid
    command: ["phasmid.services.control", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]

  braitenberg:
    <<: *phasmid
    command: ["phasmid.services.braitenberg", "--router", "tcp/router:7447", "--set", "time.mode=realtime"]
    profiles: ["braitenberg"]

  recorder:
    <<: *phasmid
    command: ["phasmid.services.recorder", "--router", "tcp/router:7447", "--out", "/runs/run.mcap"]
    volumes: ["./runs:/runs"]
