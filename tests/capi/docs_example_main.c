/* Runs the example of docs/c_api.md (compiled in front of this file by
 * run_c_test.sh) on the paper's files: it must succeed and command a finite,
 * near-hover throttle. usage: example <dir with the three files> */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

static char* slurp(const char* dir, const char* name) {
  char path[4096];
  FILE* f;
  long n;
  char* s;
  sprintf(path, "%.4000s/%s", dir, name);
  if (!(f = fopen(path, "rb"))) exit(2);
  fseek(f, 0, SEEK_END);
  n = ftell(f);
  fseek(f, 0, SEEK_SET);
  s = (char*)malloc((size_t)n + 1);
  if (!s || fread(s, 1, (size_t)n, f) != (size_t)n) exit(2);
  s[n] = 0;
  fclose(f);
  return s;
}

int main(int argc, char** argv) {
  double throttle = -1;
  int rc;
  if (argc != 2) return 2;
  rc = hover_command(slurp(argv[1], "vehicle.json"), slurp(argv[1], "controller.json"),
                     slurp(argv[1], "scenario.json"), &throttle);
  printf("docs example: returned %d, throttle %.4f\n", rc, throttle);
  return rc == 0 && isfinite(throttle) && throttle > 0.5 && throttle <= 1.0 ? 0 : 1;
}
