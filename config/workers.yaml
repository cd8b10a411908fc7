# Worker registry: which iBeacon each worker carries.
# uuid/major/minor identify the beacon; tx_power_dbm (optional) is its calibrated RSSI at 1 m,
# overriding the default of -63 dBm (the companion paper's value).
workers:
  - worker_id: w1
    name: Tanaka
    role: banksman
    beacon: {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 1}
  - worker_id: w2
    name: Suzuki
    role: labourer
    beacon: {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 2}
  - worker_id: w3
    name: Sato
    role: surveyor
    beacon: {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 3}
  - worker_id: w4
    name: Watanabe
    role: pipe layer
    beacon: {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 4, tx_power_dbm: -61.0}
  - worker_id: w5
    name: Ito
    role: labourer
    beacon: {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 5}
  - worker_id: w6
    name: Yamamoto
    role: labourer
    beacon: {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 6}
  - worker_id: w7
    name: Nakamura
    role: foreman
    beacon: {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 7}
  - worker_id: w8
    name: Kobayashi
    role: labourer
    beacon: {uuid: 6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01, major: 100, minor: 8}
