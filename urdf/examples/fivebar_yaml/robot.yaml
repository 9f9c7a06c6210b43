closed_loop: [['tip_a', 'tip_b']]
type: ['3d']
name_mot: ['hip_a', 'hip_b']
