//! Fast convolutions for CPU (im2col + matmul with an explicit backward).
