# gyrofuse_msgs/msg/GyroArray
# One sample of a co-axial gyro array: every gyro's output at one instant.
# Record it with ROS 2 (CDR encoding) or from plain code as JSON (GyroArray.schema.json).
#
# Exactly one of `voltage` and `rate` is filled: raw outputs need a calibration file
# (gyrofuse --calibration), rates are used as they are.

builtin_interfaces/Time stamp   # start of the sample interval
string[] names                  # gyro names, e.g. gyro1 .. gyroN; same order as the arrays
float64[] voltage               # raw output per gyro, V (empty when `rate` is used)
float64[] rate                  # angular rate per gyro, deg/s (empty when `voltage` is used)
float64[] temperature           # temperature per gyro, deg C (empty if not measured)
