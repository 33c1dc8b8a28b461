"""The names of the exoskeleton's joints, links and frames (no numpy: the command-line tools
that only name joints import this, not the tables)."""

JOINT_NAMES = ('shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow')
LINK_NAMES = ('link_1', 'link_2', 'link_3', 'link_4')
SENSOR_FRAMES = ('elbow_ft', 'hand_ft')
SENSOR_FRAME_OF = {'elbow': 'elbow_ft', 'hand': 'hand_ft'}  # F/T sensor name -> its frame
POINT_FRAMES = ('elbow_ft', 'hand_ft', 'hand')
BASE_FRAME = 'exo_base'
N_JOINTS = 4
