closed_loop: [['ball_2_a', 'ball_2_b'], ['ball_3_a', 'ball_3_b']]
type: ['3d', '3d']
name_mot: ['slide_1', 'slide_2', 'slide_3']
