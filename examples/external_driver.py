"""A complete external driver node: start the graph with `--driver external`, then run this
with the ROS_DOMAIN_ID that run_graph.py prints. It drives straight at 5 m/s; put your network in on_image."""
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image

from adverse_msgs.msg import VehicleControl

LOCKSTEP = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


class ExternalDriver(Node):
    def __init__(self):
        super().__init__("my_driver")
        self.speed = 0.0
        self.pub = self.create_publisher(VehicleControl, "/ego/control", LOCKSTEP)
        self.create_subscription(Odometry, "/ego/odom", self.on_odom, 10)
        self.create_subscription(Image, "/ego/camera/image_raw", self.on_image, LOCKSTEP)

    def on_odom(self, msg):
        self.speed = msg.twist.twist.linear.x

    def on_image(self, msg):
        # Your network goes here: msg.data is H x W x 3 rgb8.
        ctrl = VehicleControl(steer=0.0, throttle=0.5 if self.speed < 5.0 else 0.0, brake=0.0)
        ctrl.header.stamp = msg.header.stamp        # lockstep: answer with the image's stamp
        self.pub.publish(ctrl)


def main():
    rclpy.init()
    node = ExternalDriver()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
