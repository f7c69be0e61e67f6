#!/bin/bash
# n = 12 command-period measurement during phase 1 (experiment profile, 5 Hz).
# Usage: doc/results/jitter_n12.sh (NODE_PARAMS="-p selection_worker:=false" OUT=... for the in-tick run)
cd "$(dirname "$0")/../.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-50}
PY=.venv/bin/python
OUT=${OUT:-doc/results/jitter_n12_phase1.json}
LOGS=$(mktemp -d); ROBOT=$LOGS/robot_n12.yaml
PHI0=1.224,0.180,0.945,1.434,-1.387,-0.828,0.904,-1.570,0.709,0.373,-1.558,-1.231
TARGET=-1.161,0.822,1.441,-1.170,0.251,-0.582,-1.466,-0.520,-0.743,0.635,-0.208,-1.060
$PY -m snake_shape_ros.tools.robot_variant --joints 12 --out $ROBOT
$PY -m snake_shape_ros.nodes.controller_node --ros-args -p robot_config:=$ROBOT -p profile:=experiment ${NODE_PARAMS} > $LOGS/node.log 2>&1 &
NODE=$!
$PY test/kinematic_standin.py --seconds 900 --robot $ROBOT --phi0 $PHI0 > $LOGS/standin.log 2>&1 &
STANDIN=$!
trap 'kill $NODE $STANDIN $CLIENT 2>/dev/null; wait' EXIT
until grep -q "controller ready" $LOGS/node.log; do sleep 1; kill -0 $NODE || exit 1; done
sleep 3
$PY -m snake_shape_ros.apps.change_shape_client --target=$TARGET --timeout 600 > $LOGS/client.log 2>&1 &
CLIENT=$!
$PY -m snake_shape_ros.tools.measure_jitter --seconds ${SECONDS_WINDOW:-20} --nominal 0.2 --out $OUT
grep -i "goal\|compil\|kernel" $LOGS/node.log | head
tail -3 $LOGS/client.log
