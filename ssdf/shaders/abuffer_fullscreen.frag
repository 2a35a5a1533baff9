// abuffer_fullscreen.frag — no output: colour writes are masked off while the
// full-screen triangle only touches the stencil (init) or counts samples (query).
void main() {}
