"""Analysis of designed loops: verified norms, robust-stability certificates of the deployed
loop, classical margins. Independent of the synthesis LMIs."""
