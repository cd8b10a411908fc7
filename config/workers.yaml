# Worker registry: which iBeacons each worker carries.
# As in the companion paper, every worker carries two tags, one in each front pocket: the
# first listed (major 100) in the left pocket, the second (major 101) in the right. Two tags
# on one body are heard independently (own advertising phase, own fading) and the body blocks
# them at different headings, so the fusion merges them into one series per worker.
# A worker with one tag may give  beacon: {uuid, major, minor}  instead of a list.
# uuid/major/minor identify a beacon (each beacon belongs to one worker only);
# tx_power_dbm (optional, per beacon) is its calibrated RSSI at 1 m, overriding the default of
# -63 dBm (the companion paper's value).
workers:
  - worker_id: w1
    name: Tanaka
    role: banksman
    beacons:
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 1}
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 101, minor: 1}
  - worker_id: w2
    name: Suzuki
    role: labourer
    beacons:
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 2}
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 101, minor: 2}
  - worker_id: w3
    name: Sato
    role: surveyor
    beacons:
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 3}
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 101, minor: 3}
  - worker_id: w4
    name: Watanabe
    role: pipe layer
    beacons:
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 4, tx_power_dbm: -61.0}
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 101, minor: 4}
  - worker_id: w5
    name: Ito
    role: labourer
    beacons:
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 5}
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 101, minor: 5}
  - worker_id: w6
    name: Yamamoto
    role: labourer
    beacons:
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 6}
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 101, minor: 6}
  - worker_id: w7
    name: Nakamura
    role: foreman
    beacons:
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 7}
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 101, minor: 7}
  - worker_id: w8
    name: Kobayashi
    role: labourer
    beacons:
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 8}
      - {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 101, minor: 8}
