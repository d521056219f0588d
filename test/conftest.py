"""Test session set-up: DDS on loopback and a private ROS domain for this run."""
import os
import random

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
if 'ROS_DOMAIN_ID' not in os.environ:
    os.environ['ROS_DOMAIN_ID'] = str(random.Random(os.getpid()).randint(5, 95))
os.environ.setdefault('MPLBACKEND', 'Agg')
