# One guess at what an object is, with no position attached.

# Which class the guess names. Here: the classifier's label, or "unknown".
string class_id

# How sure the detector is of this class, 0 to 1.
float64 score
