"""A cascaded PD controller in the loop of an aftdo_ros graph (docs/contract.md).

Pure rclpy + numpy, nothing from aftdo_ros. Start the graph without its controller,
then this node on the same domain (``aftdo run paper_b --controller aftdo --without
position_node,attitude_node --domain-id 42``; ``ROS_DOMAIN_ID=42 python3 pd_controller_node.py``).
Per ``sensors/odom``: position PD -> thrust vector -> attitude PD on SO(3) -> torques ->
rotor speeds (allocation from ``run/info``) on ``control/motor_cmd``, the same stamp.
"""
import json
import math

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

STREAM = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def rot(q):
    """Rotation matrix body -> odom of a quaternion [x, y, z, w]."""
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


class PDController(Node):
    """Cascaded PD: position (odom, ENU) -> attitude (base_link, FLU) -> rotor speeds."""

    def __init__(self):
        super().__init__('pd_controller')
        # matched subscribers to wait for: motor_cmd (sim, injector, observer, recorder) and
        # control/reference (recorder); without a recorder: 3 and 0
        self.declare_parameter('expect_subscribers', 4)
        self.declare_parameter('expect_reference_subscribers', 1)
        for name, value in (('kp_pos', 4.0), ('kd_pos', 3.5), ('kp_att', 100.0),
                            ('kd_att', 18.0), ('tilt_max_deg', 35.0)):
            self.declare_parameter(name, value)
        self.vehicle = None
        self.goal = None          # (p (3) m, yaw rad) from run/info, then control/goal
        self.held = []            # sensors/odom that came before run/info
        self.pub = self.create_publisher(JointState, 'control/motor_cmd', STREAM)
        self.ref_pub = self.create_publisher(PoseStamped, 'control/reference', STREAM)
        self.sub = self.create_subscription(Odometry, 'sensors/odom', self.on_odom, STREAM)
        self.create_subscription(String, 'run/info', self.on_info, LATCHED)
        self.create_subscription(PoseStamped, 'control/goal', self.on_goal, STREAM)
        self.timer = self.create_timer(0.05, self.check_ready)

    def check_ready(self):
        """Readiness: once our endpoints are matched, subscribe to the run/ready marker."""
        want = self.get_parameter('expect_subscribers').value
        want_ref = self.get_parameter('expect_reference_subscribers').value
        if (self.pub.get_subscription_count() >= want and self.sub.get_publisher_count() >= 1
                and self.ref_pub.get_subscription_count() >= want_ref):
            self.create_subscription(String, 'run/ready', lambda _m: None, STREAM)
            self.get_logger().info('endpoints matched: run/ready marker created')
            self.timer.cancel()

    def on_info(self, msg):
        info = json.loads(msg.data)
        v = info['vehicle_model']
        r = v['arm_length']
        xy = ([(r, 0), (0, r), (-r, 0), (0, -r)] if v['layout'] == 'plus' else
              [(s * r / math.sqrt(2), t * r / math.sqrt(2))
               for s, t in ((1, 1), (-1, 1), (-1, -1), (1, -1))])
        c = v['k_m'] / v['k_f']
        alloc = np.array([[1.0] * 4, [y for _x, y in xy], [-x for x, _y in xy],
                          [-s * c for s in v['spin']]])
        self.vehicle = dict(v, inertia=np.array(v['inertia']), alloc_inv=np.linalg.inv(alloc))
        ref = info.get('reference', {})
        if self.goal is None:
            p = ref.get('position') or ref.get('center', [0.0, 0.0]) + [ref.get('altitude', 1.0)]
            self.goal = (np.array(p, float), float(ref.get('yaw', 0.0)))
        for odom in self.held:
            self.on_odom(odom)
        self.held = []

    def on_goal(self, msg):
        q, p = msg.pose.orientation, msg.pose.position
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        self.goal = (np.array([p.x, p.y, p.z]), yaw)

    def on_odom(self, msg):
        if self.vehicle is None:
            self.held.append(msg)
            return
        g, v = self.get_parameter, self.vehicle
        pp, oo = msg.pose.pose.position, msg.pose.pose.orientation
        p = np.array([pp.x, pp.y, pp.z])
        R = rot(np.array([oo.x, oo.y, oo.z, oo.w]))
        lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
        vel = R @ np.array([lin.x, lin.y, lin.z])   # the twist is in base_link
        w = np.array([ang.x, ang.y, ang.z])
        p_ref, yaw_ref = self.goal
        # position loop: desired force in odom, tilt-limited
        acc = g('kp_pos').value * (p_ref - p) - g('kd_pos').value * vel
        f = v['mass'] * (acc + np.array([0.0, 0.0, v['gravity']]))
        f[2] = max(f[2], 0.1 * v['mass'] * v['gravity'])
        tmax = math.tan(math.radians(g('tilt_max_deg').value))
        horiz = np.linalg.norm(f[:2])
        if horiz > tmax * f[2]:
            f[:2] *= tmax * f[2] / horiz
        thrust = float(f @ R[:, 2])
        zb = f / np.linalg.norm(f)
        yb = np.cross(zb, [math.cos(yaw_ref), math.sin(yaw_ref), 0.0])
        yb /= np.linalg.norm(yb)
        R_d = np.column_stack([np.cross(yb, zb), yb, zb])
        # attitude loop: e_R = vee(R_d^T R - R^T R_d) / 2, desired body rate 0
        E = 0.5 * (R_d.T @ R - R.T @ R_d)
        e_r = np.array([E[2, 1], E[0, 2], E[1, 0]])
        J = v['inertia']
        tau = J * (-g('kp_att').value * e_r - g('kd_att').value * w) + np.cross(w, J * w)
        forces = v['alloc_inv'] @ np.concatenate([[thrust], tau])
        omega = np.sqrt(np.clip(forces, 0.0, None) / v['k_f'])
        out = JointState()
        out.header.stamp = msg.header.stamp   # the contract: the measurement's stamp
        out.name = ['motor1', 'motor2', 'motor3', 'motor4']
        out.velocity = [float(x) for x in np.clip(omega, v['omega_min'], v['omega_max'])]
        self.pub.publish(out)
        ref = PoseStamped()   # the reference tracked, for the analysis (same stamp)
        ref.header.stamp, ref.header.frame_id = msg.header.stamp, 'odom'
        ref.pose.position.x, ref.pose.position.y, ref.pose.position.z = map(float, p_ref)
        ref.pose.orientation.z = math.sin(yaw_ref / 2)
        ref.pose.orientation.w = math.cos(yaw_ref / 2)
        self.ref_pub.publish(ref)


def main():
    rclpy.init()
    node = PDController()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
