"""Forward kinematics and the geometric Jacobian from a DH table."""
