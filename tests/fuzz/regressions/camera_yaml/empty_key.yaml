%YAML:1.
 r:3
 :