"""A minimal node for bring-up tests: publishes a counter on ``tick`` at ``rate_hz``."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from rclpy.node import Node
from ros_cw_safety.config import meta, validate
from ros_cw_safety.ros.node_main import log_effective_config, main_for
from ros_cw_safety.ros.params import declare_config
from ros_cw_safety.ros.qos import RELIABLE_QOS
from std_msgs.msg import String


@dataclass(frozen=True)
class TickerConfig:
    """Config of the test ticker."""

    rate_hz: float = field(default=10.0, metadata=meta('Publish rate.', min=0.1, max=100.0))

    def __post_init__(self) -> None:
        validate(self)


class TickerNode(Node):
    """Publishes '<pid>:<n>' so a test can tell a restarted process from the first one."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__('ticker', **kwargs)
        self.cfg = declare_config(self, TickerConfig)
        log_effective_config(self, self.cfg)
        self._pub = self.create_publisher(String, 'tick', RELIABLE_QOS)
        self._n = 0
        self.create_timer(1.0 / self.cfg.rate_hz, self._tick)

    def _tick(self) -> None:
        self._n += 1
        self._pub.publish(String(data=f'{os.getpid()}:{self._n}'))


main = main_for(TickerNode)

if __name__ == '__main__':
    main()
